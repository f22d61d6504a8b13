"""Views of a run that show where and when queues are: the time-space diagram
(``timespace``) and the cumulative counts at edge boundaries (``ncurves``). Each module
computes its numbers from a run's tidy table (pure functions) and draws them."""
