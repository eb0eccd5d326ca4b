"""Each role's share of a cycle, as an asyncio driver around its pure protocol object.

A host runs the roles its deployment entry gives it (:class:`~..host.Host` calls
their phases in the cycle's order):

* :mod:`.behavior`: a :class:`~distarch.goals.GoalSet`: goals, requests, act;
* :mod:`.mutex`: auction houses: the maxima and the awards;
* :mod:`.device`: a device set whose actuators it gates and drives;
* :mod:`.clock`: opens each cycle, schedules people's goal changes, reports each
  cycle (the record) and stops the run.

Each role decides through :mod:`..protocol` (no await there), receives and sends
through the host's :class:`~..endpoint.Endpoint` and waits with :mod:`..waiting`.
"""
