"""The pytest harness for deployments: :mod:`distarch.runtime.testing` under the name
users import (``from distarch.testing import start_deployment``). The fixture
``distarch_deployment`` is registered with pytest when distarch is installed."""

from .runtime.testing import RunningDeployment, distarch_deployment, start_deployment

__all__ = ["RunningDeployment", "distarch_deployment", "start_deployment"]
