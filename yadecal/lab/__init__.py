"""The virtual laboratory: micro-parameters and their defaults, specimens, the engines (YADE
scenes and LIGGGHTS decks shipped as package data), the run store and batch execution.

Step 1 of the pipeline: a request (test, model, parameters, specimen, seed) in, measured
macro-properties out, every run cached in the store."""
