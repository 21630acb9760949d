"""The hen-house experiment end to end (:mod:`.experiment`) and its figures and HTML page (:mod:`.report`): a
layer above the simulator, the mapping pipeline and the evaluation, which none of them imports."""
