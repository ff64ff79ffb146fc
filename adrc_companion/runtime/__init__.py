"""The runtime: the real-time loop, its safety watchdogs and the run folder it leaves."""
