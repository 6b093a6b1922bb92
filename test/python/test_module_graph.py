"""Honest layers (issue 17): the modules of include/flock_slam/ and src/
(common, geometry, io, map, matching, filter, flock, slam, sim: the core;
ros, with its dds/ part, and nodes: the ROS side) include each other without
a cycle, and the core includes nothing of ROS, Fast DDS or the generated
messages."""
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
CORE = {"common", "geometry", "io", "map", "matching", "filter", "flock", "slam", "sim"}
ROS_SIDE = {"ros", "nodes"}
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^">]+)[">]', re.M)
# What only the ROS side may include: ROS, its messages, Fast DDS, the generated types.
FOREIGN = re.compile(r"^(ros|rosbag|tf2|tf2_ros|sensor_msgs|nav_msgs|geometry_msgs|std_msgs|std_srvs|tf2_msgs|"
                     r"fastdds|fastrtps|fastcdr|xmlrpcpp)/|^FlockWire|^flock_slam/[A-Z]")


def module_of_file(path):
    rel = os.path.relpath(path, ROOT).split(os.sep)
    if rel[0] == "include":
        return rel[2]
    return rel[1]


def module_of_include(name):
    if name.startswith("flock_slam/"):
        part = name.split("/")[1]
        if part[:1].isupper() or part.endswith(".h"):
            return "messages"  # generated: flock_slam/FlockExchange.h
        return part
    return None


def sources():
    for top in ("include/flock_slam", "src"):
        for d, _, files in os.walk(os.path.join(ROOT, top)):
            for f in files:
                if f.endswith((".h", ".cpp")):
                    yield os.path.join(d, f)


def graph():
    edges, foreign = {}, []
    for path in sources():
        m = module_of_file(path)
        edges.setdefault(m, set())
        for name in INCLUDE.findall(open(path, encoding="utf-8").read()):
            target = module_of_include(name)
            if target and target != m:
                edges[m].add(target)
            if m in CORE and FOREIGN.search(name):
                foreign.append("%s includes %s" % (os.path.relpath(path, ROOT), name))
    return edges, foreign


def find_cycle(edges):
    """A cycle of modules as a list (first == last), or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(edges.get(m, ())):
            if state.get(t) == "open":
                return stack[stack.index(t):] + [t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        state[m] = "done"
        return None

    for m in sorted(edges):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_modules_form_no_cycle():
    edges, _ = graph()
    assert CORE | ROS_SIDE <= set(edges), sorted(edges)
    assert find_cycle(edges) is None, " -> ".join(find_cycle(edges))


def test_the_core_includes_nothing_of_ros():
    edges, foreign = graph()
    assert not foreign, "\n".join(foreign)
    for m in CORE:
        assert not edges[m] & (ROS_SIDE | {"messages", "dds"}), (m, sorted(edges[m]))
    assert "dds" not in edges, "the DDS glue lives under ros/dds/"
