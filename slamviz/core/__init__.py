"""The numerics: records, models, filters, step results, evaluation and statistics.

numpy and scipy only: nothing here imports Rerun, argparse or anything that prints, so a
notebook, a worker process or a test can use the filter alone.
"""
