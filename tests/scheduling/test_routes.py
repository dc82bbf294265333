"""The routes search (ruin and recreate) on small models whose optimum is known."""

import spdl
from spdl.scheduling.dispatch import dispatch
from spdl.scheduling.routes import Routes, improve_routes
from spdl.scheduling.verify import verify
from spdl.semantics.instance import Instance

LINE = """
model line { metric = manhattan; objective = makespan; }
operation visit;
robot a { at = (0, 0); speed = 1 m/s; can visit = 1 s; }
robot b { at = (10, 0); speed = 1 m/s; can visit = 1 s; }
""" + "".join(f"job j{i} {{ at = ({x}, 0); plan {{ visit }} }}\n" for i, x in enumerate([9, 1, 8, 2, 7, 3, 6, 4]))


def test_two_robots_split_a_line_at_its_middle():
    # a does 1, 2, 3, 4 (4 s travel + 4 s work = 8); b does 9, 8, 7, 6 (the same): 8 is optimal
    model = spdl.loads(LINE)
    instance = Instance(model)
    warm = dispatch(model, "greedy", commit="early", instance=instance)
    best = improve_routes(model, warm, 1.0, seed=1, instance=instance)
    assert verify(model, best) == [] and best.makespan == 8


def test_decoding_keeps_precedence_and_continuity():
    text = """
    operation grasp, weld;
    point p { at = (0, 0); } point q { at = (5, 0); }
    robot g { at = p; speed = 1 m/s; can grasp = 2 s; }
    robot w { at = q; speed = 1 m/s; can weld = 3 s; }
    job a { at = p; plan { grasp } }
    job b { at = q; plan { grasp, weld } }
    job c { at = q; plan { weld } }
    precedence a -> b; precedence c -> b;
    continuity a -> b on grasp;
    """
    model = spdl.loads(text)
    instance = Instance(model)
    warm = dispatch(model, "ect", commit="early", instance=instance)
    best = improve_routes(model, warm, 0.5, seed=0, instance=instance)
    assert verify(model, best) == [] and best.makespan <= warm.makespan
    routes = Routes(instance)
    choice, seqs = routes.from_schedule(best)
    cost, *_ = routes.cost(choice, seqs)
    assert cost[0] == 0 and cost[1] * instance.tick == best.makespan
