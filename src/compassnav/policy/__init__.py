"""The navigation policy's model-side helpers.

:mod:`compassnav.policy.decoding` holds masked multiple-choice decoding (a transformers
``LogitsProcessor`` and a regex for vLLM structured outputs). It imports transformers and
torch, so nothing here imports it at package import time: ``import compassnav.policy``
stays light.
"""
