"""Built-in tasks: importing a module registers its task (:func:`buds.sim.task.register_task`).

The import order is the registry's order, which reports and ``buds reproduce --task all`` follow: the paper's.
"""

from buds.sim.tasks import pepper_grinder, jacket_zip, marker_cap, cut_vegetable, empty  # noqa: F401, I001
