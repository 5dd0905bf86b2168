"""Self-contained HTML reports: page assembly (:mod:`.html`), figures (:mod:`.figures`)
and the per-material and index pages (:mod:`.material` with its :mod:`.inputs`,
:mod:`.material_tables` and :mod:`.curves`; :mod:`.index`)."""
