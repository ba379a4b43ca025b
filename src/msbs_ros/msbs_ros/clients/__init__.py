"""Command-line clients of a running graph: ``msbs sim-ctl`` (the plant's pause, step and reset) and the service
request helper that it and ``msbs bag ctl`` (``msbs_ros.bag.control``) share."""
