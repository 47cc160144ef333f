"""Identification: fit subsystem models to bench logs (``hevval identify``).

``battery`` (V_oc, R_0 and RC branches, eqs. (8)-(11)), ``roadload`` (A, B, C of
eq. (25)), ``fuel_meter`` (meter lag and fuel-map scale, eqs. (2), (3)); ``lsq``
holds the shared least-squares machinery, ``writer`` the vehicle-directory
output, ``evaluate`` the train/test scoring through ``validate``'s checks and
``job`` the whole command.  See docs/identify.md.
"""
