"""Where and how the code runs: the process pool shared by the batch jobs, and the machine and commit.

=====================  ================================================================================
:mod:`.parallel`       :func:`process_map` and :func:`share_tasks` on local worker processes
:mod:`.provenance`     the machine and commit a result was measured on
=====================  ================================================================================
"""
