"""PDF reports: every stage's results in one document (issue 6)."""
