"""The experiments behind the measuring verbs and the results files, one module per verb or question.

Each follows one pattern, under the same names: ``run`` trains and measures what is not yet in its results
file, appending one JSON line per finished run (a kill loses at most that run, a rerun resumes); ``load``
reads a results file back where rows need filtering; ``summarize`` turns the rows into mean ± std over
seeds with its test; ``format_summary`` prints the summary as the notebooks and the verbs show it (where a
module has none, :func:`m3g_lite.evaluate.format_table` prints its summary). Call them through the module:
``ablate_predictor.summarize(rows)``. ``results/README.md`` says which file each writes, who reads it and
what it costs.

- ``ablate_tokenizer`` (``ablate-tokenizer``): run, summarize, format_summary;
- ``hands_capacity``: run (notebook 04 section 6 reads its rows);
- ``sweep_health`` (``sweep-health``): run, summarize, format_summary; the recipe comparison
  ``recipe_summary`` / ``format_recipes``;
- ``ablate_predictor`` (``ablate-predictor``): run, load, summarize, and ``significant_differences``;
- ``heldout_evaluation``: run, summarize, and what explains them (FGD on few clips, the tokenizers' ceiling,
  FGD part by part, the face's channel gains);
- ``stream_quality``: run, summarize, format_summary, and ``paired_difference``;
- ``learning_curves``: run, load, ``best_step``, ``plot_curves``;
- ``human_speech``: run (one JSON file, its must-show inside);
- ``face_path``: ``face_path`` measures in memory (notebook 06 section 5a prints it).
"""
