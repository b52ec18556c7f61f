"""The model as the run time sees it: parameters, the one loader of the generated kernels,
the kernels' function types for compiled code, and the checks of model options.

- :mod:`~railhunt.model.params`: canonical parameters (defaults, units, sources),
  :class:`~railhunt.model.params.Parameters`, validation, TOML files.
- :mod:`~railhunt.model.kernels`: loads and checks generated/ (the manifest, staleness),
  :class:`~railhunt.model.kernels.Kernels`.
- :mod:`~railhunt.model.compiled`: the kernels' numba function types, passed by address.
- :mod:`~railhunt.model.forms`: the complex directional forms B and C.
- :mod:`~railhunt.model.inputs`: the API's model options and speed range, checked.
- :mod:`~railhunt.model.sourcehash`: the hash of derivation/ (standard library only).
- :mod:`~railhunt.model.contactfn`, :mod:`~railhunt.model.creepfn`: the compiled
  functions the generated kernels call (the profile table, Polach's ``H(z)``).

Imports nothing above it; importing this package loads nothing.
"""
