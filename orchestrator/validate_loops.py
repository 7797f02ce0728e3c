"""Algebraic-loop detection: cycles through the connections and the FMUs' direct
feedthrough (`ModelView.feedthrough`). An error under Gauss-Seidel, where the step
order cannot honour it; a warning under Jacobi, which delays every connection by
one step anyway."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterable, Mapping

from .graph_cycles import cycle_in, strongly_connected
from .model_view import view_of
from .problems import Problem

if TYPE_CHECKING:
    from .scenario.model import Scenario


def algebraic_loops(scenario: "Scenario", mds: Mapping[str, Any],
                    connections: Iterable[int] | None = None) -> list[tuple[list[str], int]]:
    """Cycles of direct feedthrough: [(["D1.tau" , "plant.axle1.tau", ..., "D1.tau"], first connection index)].
    `mds`: instance -> its `ModelView` (or fmpy ModelDescription)."""
    indices = list(range(len(scenario.connections))) if connections is None else list(connections)
    graph: dict[str, list[str]] = {}
    edge_conn: dict[tuple[str, str], int] = {}
    inputs_used: dict[str, set[str]] = {}
    for i in indices:
        c = scenario.connections[i]
        if c.delay:
            continue   # a delayed connection carries t_k values: it breaks any loop
        graph.setdefault(c.source, []).append(c.target)
        edge_conn[(c.source, c.target)] = i
        inputs_used.setdefault(c.dst, set()).add(c.dst_var)
    for inst, used in inputs_used.items():
        md = mds.get(inst)
        if md is None:
            continue
        for output, deps in view_of(md).feedthrough.items():
            for dep in deps & used:
                graph.setdefault(f"{inst}.{dep}", []).append(f"{inst}.{output}")
    loops = []
    for component in strongly_connected(graph):
        if len(component) < 2:
            continue
        cycle = cycle_in(component, graph)
        # point at the most derived connection of the cycle: the one an extending file added
        first = max((edge_conn[(a, b)] for a, b in zip(cycle, cycle[1:]) if (a, b) in edge_conn), default=0)
        loops.append((cycle, first))
    return loops


def check_loops(scenario: "Scenario", views: Mapping[str, Any], good: list[int], out: list[Problem]) -> None:
    """A problem per algebraic loop through the valid connections `good`."""
    severity = "warning" if scenario.algorithm == "jacobi" else "error"
    for cycle, first in algebraic_loops(scenario, views, good):
        instances = sorted({node.split(".", 1)[0] for node in cycle})
        out.append(scenario.problem(
            severity, f"connections[{first}]", "algebraic loop (direct feedthrough, no delay): " + " -> ".join(cycle),
            "if an output does not depend on its inputs at the same time, the FMU must say so in "
            "ModelStructure/Outputs (dependencies=\"\")" + (f" for {', '.join(instances)}" if instances else "")
            + "; or break the loop with algorithm = \"jacobi\""))
