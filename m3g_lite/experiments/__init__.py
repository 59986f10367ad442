"""The experiments behind the measuring verbs and the results files, one module per verb or question.

Each follows one pattern: *run* trains and measures what is not yet in its results file, appending one
JSON line per finished run (a kill loses at most that run, a rerun resumes); *summarise* reads the rows
back as mean ± std over seeds with its test; *format* prints the summary as the notebooks and the verbs
show it. ``results/README.md`` says which file each writes, who reads it and what it costs.

=====================  ==========================  =====================================  ==========================
module                 run                         summarise                              format
=====================  ==========================  =====================================  ==========================
``ablate_tokenizer``   ``run_ablation``            ``summarize_results``                  ``format_tokenizer_table``
``hands_capacity``     ``run_hands_capacity``      (notebook 04 section 6)                (notebook 04 section 6)
``sweep_health``       ``sweep_health``            ``summarize_health``,                  ``format_health``,
                                                   ``recipe_summary``                     ``format_recipes``
``ablate_predictor``   ``run_generation_ablation`` ``summarize_ablation``,                ``evaluate.format_table``
                                                   ``significant_differences``
``stream_quality``     ``run_stream_quality``      ``summarize_stream_quality``,          ``format_stream_quality``
                                                   ``paired_difference``
``learning_curves``    ``run_curve``               ``load_curves``, ``best_step``         ``plot_curves``
``human_speech``       ``study`` (one JSON file)   (inside ``study``: the must-show)      ``scripts/.../human_speech.py``
=====================  ==========================  =====================================  ==========================
"""
