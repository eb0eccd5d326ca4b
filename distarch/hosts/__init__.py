"""Process entry points: one host of a deployment (:mod:`.process`) and the launcher
that starts every host of a deployment on this machine (:mod:`.launcher`)."""
