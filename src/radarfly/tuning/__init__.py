"""Gain tuning: a seeded differential evolution of a controller's design knobs on a training set.

=====================  ================================================================================
:mod:`.space`          the knobs each controller exposes, their bounds and their ``[controller]`` keys
:mod:`.objective`      one evaluation: the candidate flown on the training references and disturbances
:mod:`.optimise`       ``tune``: the bounded, seeded search
:mod:`.replay`         the search's candidates in lockstep rounds, with the one-by-one search's result
=====================  ================================================================================
"""
