"""PX4's logger: ULog files of the vehicle's topics (logger.py), the file format (ulog.py)."""
from froshe_flight.px4.logger.logger import Logger, LoggerError, read_topics

__all__ = ["Logger", "LoggerError", "read_topics"]
