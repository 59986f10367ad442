"""The experiments behind the measuring verbs: each runs, appends its results, summarises and formats."""
