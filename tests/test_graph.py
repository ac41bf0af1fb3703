"""Render-graph compile on the CPU: culling, ordering, validation; and the plans the
renderer builds for real scenes."""
import pytest

from wgpu_tex.graph import GraphError, Pass, compile_graph


def P(name, reads=(), writes=(), needed=True, kind="draw"):
    return Pass(name, kind, tuple(reads), tuple(writes), needed=needed)


def test_culls_passes_no_output_depends_on():
    plan = compile_graph([P("a", writes=["x"]), P("b", writes=["unused"]),
                          P("c", reads=["x"], writes=["out"])], ["out"])
    assert plan.names == ["a", "c"]
    assert "b" in plan.culled and "no requested output" in plan.culled["b"]


def test_culls_unneeded_and_orders_writers_before_readers():
    passes = [P("read", reads=["tex"], writes=["out"]), P("gen", writes=["tex"]),
              P("extra", writes=["tex2"], needed=False)]
    plan = compile_graph(passes, ["out"])
    assert plan.names == ["gen", "read"]
    assert plan.culled["extra"] == "not needed by the scene"


def test_chain_of_draws_into_one_target_keeps_declaration_order():
    passes = [P("d0", writes=["color"]), P("d1", reads=["color"], writes=["color"]),
              P("d2", reads=["color"], writes=["color"]), P("rb", reads=["color"], writes=["img"])]
    assert compile_graph(passes, ["img"]).names == ["d0", "d1", "d2", "rb"]


def test_read_without_writer_names_pass_and_resource():
    with pytest.raises(GraphError, match=r"'draw' reads 'volume'"):
        compile_graph([P("draw", reads=["volume"], writes=["out"])], ["out"])


def test_unknown_output_and_duplicates_and_cycles():
    with pytest.raises(GraphError, match="written by no pass"):
        compile_graph([P("a", writes=["x"])], ["y"])
    with pytest.raises(GraphError, match="unique"):
        compile_graph([P("a", writes=["x"]), P("a", writes=["x"])], ["x"])
    with pytest.raises(GraphError, match="cycle"):
        compile_graph([P("a", reads=["y"], writes=["x"]), P("b", reads=["x"], writes=["y"])], ["x"])


def test_renderer_plan_for_a_torus_only_scene_culls_other_resources():
    from wgpu_tex import make_object, make_scene
    from wgpu_tex.graph.frame import frame_passes
    scene = make_scene([make_object("torus")], msaa=4)
    plan = compile_graph(*frame_passes(scene))
    assert plan.names == ["make:brick", "frame-uniforms", "generate:0:torus", "draw:0:torus",
                          "resolve", "readback"]
    assert {"make:marble", "make:hills"} <= set(plan.culled)
    text = plan.explain()
    assert "make:marble" in text and "culled" in text


def test_renderer_plan_hidden_object_is_culled_with_reason():
    from wgpu_tex import make_object, make_scene
    from wgpu_tex.graph.frame import frame_passes
    a, b = make_object("carve"), make_object("torus")
    b.visible = False
    plan = compile_graph(*frame_passes(make_scene([a, b], msaa=1)))
    assert "draw:1:torus" in plan.culled and plan.culled["draw:1:torus"] == "not needed by the scene"
    assert "make:brick" in plan.culled
    assert plan.names == ["make:marble", "frame-uniforms", "upload:mesh:0", "draw:0:carve",
                          "readback"]
