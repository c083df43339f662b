"""bodyimage: toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulder complex)."""

__version__ = "0.1.0"
