"""The report's error: bad or contract-breaking records in the tracking store."""


class ReportError(Exception):
    """A tracked run or artifact the report cannot use; the message names the run or file."""
