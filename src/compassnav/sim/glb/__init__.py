"""The ``glb`` scene backend: scene folders in HM3D v0.2's layout behind the ``Simulator`` protocol."""
