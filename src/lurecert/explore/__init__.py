"""The explore wing: simulation of the real contact, the property-campaign engine (serial and
Dask executors), design sweeps and falsification. Nothing here proves anything.
"""
