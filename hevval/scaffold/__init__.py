"""A user's first files: the bench sample to try hevval on (:mod:`.example`) and a mapping
scaffolded from a user's own log (:mod:`.mapping_guess`)."""
