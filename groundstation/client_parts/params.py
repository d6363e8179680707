"""Parameters: read, write until confirmed, list.

It is a part of `groundstation.client.VehicleClient`, which supplies
``core``, ``state``, ``_run``, ``_send``, ``_now``, ``wait_for`` and the
other parts' methods; it is not used on its own.
"""

from __future__ import annotations

from groundstation.client_parts.checks import check_param_name
from groundstation.params import ParamValue
from groundstation.transactions import ParamList, ParamRead, ParamSet

__all__ = ["Params"]


class Params:
    """The parameter protocol's methods."""

    async def get_param_value(self, name: str, *, timeout_s: float = 1.0, retries: int = 5) -> ParamValue:
        """Read one parameter (PARAM_REQUEST_READ, retried): the full `ParamValue`."""
        check_param_name(name)
        return await self._run(ParamRead(name, encoding=self.core.param_encoding, timeout_s=timeout_s,
                                         retries=retries))  # fmt: skip

    async def get_param(self, name: str, **kwargs) -> int | float:
        """Read one parameter's value (int for integer parameters)."""
        return (await self.get_param_value(name, **kwargs)).value

    async def set_param(self, name: str, value: int | float, param_type: int | None = None, *,
                        timeout_s: float = 1.0, retries: int = 5) -> ParamValue:  # fmt: skip
        """Write a parameter and wait until the vehicle's PARAM_VALUE confirms it.

        Parameters
        ----------
        name : str
        value : int or float
        param_type : int, optional
            MAV_PARAM_TYPE; read from the vehicle (or its cached PARAM_VALUE) when None.

        Returns
        -------
        ParamValue
            As the vehicle reported it.

        Raises
        ------
        ParamError
            Unknown parameter, or the vehicle refused (``actual`` holds the value in effect).
        ParamTimeout
        ValueError
            A value that does not fit the type (nothing is sent).
        """
        check_param_name(name)
        if param_type is None:
            cached = self.core.params.get(name)
            param_type = cached.param_type if cached is not None else (await self.get_param_value(name)).param_type
        t = ParamSet(name, value, param_type, encoding=self.core.param_encoding, timeout_s=timeout_s, retries=retries)
        return await self._run(t)

    async def list_params(self) -> dict[str, ParamValue]:
        """Every parameter (PARAM_REQUEST_LIST, then the missing ones by index): name -> `ParamValue`.

        The values also land in ``core.params`` (which every PARAM_VALUE updates).
        """
        return await self._run(ParamList(encoding=self.core.param_encoding))

    get_params = list_params
