"""Experiments: Table I, learning, steering; each returns a metrics dict."""
