"""Built-in tasks; importing this package registers them."""

from buds.sim.tasks import empty  # noqa: F401
