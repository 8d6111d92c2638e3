"""Tools: the ``flv-ros`` command line, bag utilities, reports and plots."""
