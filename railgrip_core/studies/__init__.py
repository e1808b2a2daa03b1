"""Studies on top of the model and the controllers: the anti-slip benchmark family and its yardstick,
the controller studies, the contact models side by side."""
