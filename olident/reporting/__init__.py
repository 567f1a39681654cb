"""PDF reports: every stage's results in one document."""
