"""Offline analysis of recorded runs (no ROS imports): bag I/O, scoring, figures, reports."""
