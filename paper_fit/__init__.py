"""Re-derivation of the chapter's initial-guess constants (15.14) and its Figure 15.2."""
