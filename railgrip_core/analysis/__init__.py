"""What a recorded run says: closed-loop metrics, the report and the plot of `railgrip inspect`."""
