"""The plant file: YAML reading, the strict schema, validation into frozen records, continuous-time sampling and the documented limits.

Stage 2 of the pipeline: the edge where input is validated once. Errors are
:class:`~cpsdesign.errors.InputError` with YAML paths (``design.modes.nominal.Q_r2.diag[1].den``).

* :mod:`.read` -- :func:`~.read.load_plant`, :func:`~.read.parse_plant` and friends;
* :mod:`.types` -- the validated records (``Plant``, ``PlantFile``, ``DesignSpec``, ...);
* :mod:`.schema`, :mod:`.moving_target_schema` -- the structural schema;
* :mod:`.scenarios`, :mod:`.moving_target` -- the ``scenarios:``/``report:`` and ``design.moving_target`` sections;
* :mod:`.continuous` -- ``plant.continuous: true`` and its sampling;
* :mod:`.from_statespace` -- a plant file from a python-control system;
* :mod:`.limits` -- the documented limits; :mod:`.yamlio` -- the one YAML reader and writer.
"""
