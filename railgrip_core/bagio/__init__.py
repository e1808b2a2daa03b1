"""Bags: CDR, the bundled message definitions, the MCAP writer, the reader, the bag-writer process,
the topic names and the recording of a run's periods.  No ROS."""
