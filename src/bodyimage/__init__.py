"""bodyimage: toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulders)."""

__version__ = "0.1.0"
