"""Into OpenSim: a shipped full-body model scaled to the tracked subject, and OpenSim's
inverse kinematics of pfmocap's virtual markers on it (needs the ``opensim`` package,
``pip install 'pfmocap[opensim]'``).

* :mod:`~pfmocap.osim.model` — the shipped model with pfmocap's markers, scaled to a
  subject, its joints moved onto the subject's joint centres, its surface markers placed.
* :mod:`~pfmocap.osim.kinematics` — the IK run into a folder (markers, scaled model,
  coordinates, marker errors), and its angles against a truth's.
"""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "model": ("ScaledModel", "generic_model", "scaled_model", "require_opensim"),
    "kinematics": ("OpenSimRun", "opensim_folder", "read_storage", "angles_against"),
})
