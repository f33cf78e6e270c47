"""Tables and figures of a sweep, as pure functions of its run directories (docs/experiments.md).

``collect`` finds and reads the run directories and groups them by setting and algorithm;
``tables`` computes the paper's table columns and rliable's IQM and probability of
improvement; ``figures`` draws learning curves, sensitivity and runtime figures.
"""
