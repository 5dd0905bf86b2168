"""Self-contained HTML reports: page assembly (:mod:`.html`), figures (:mod:`.figures`)
and the per-material and index pages (:mod:`.material`, :mod:`.index`)."""
