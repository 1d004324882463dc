"""Observer models: how an observer turns what it saw into a belief over the goals
(docs/method.md section 15). One module per model, one registry (`registry`)."""
