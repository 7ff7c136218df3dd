# slam_eval library and CLI: added by the evaluator work.
