"""The back end: a pose graph over the filter's processed scans that closes loops (:mod:`.backend`, with
:mod:`.submaps`, :mod:`.loops` and the robust least squares of :mod:`.graph`; run beside the filter by
:mod:`.background`), and every scan located again in the final map (:mod:`.relocate`)."""
