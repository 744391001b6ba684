"""Figure helpers: obstacle wireframes are cut to the view box (matplotlib 3D axes do not clip)."""
import numpy as np

from aerial_cap_planner.plots import _clip_segment, _clipped

LO, HI = np.zeros(3), np.ones(3)


def test_segment_crossing_the_box_is_cut_at_its_faces():
    seg = _clip_segment(np.array([-1.0, 0.5, 0.5]), np.array([2.0, 0.5, 0.5]), LO, HI)
    assert np.allclose(seg, [[0.0, 0.5, 0.5], [1.0, 0.5, 0.5]])


def test_segments_outside_or_inside():
    assert _clip_segment(np.array([2.0, 2.0, 2.0]), np.array([3.0, 2.0, 2.0]), LO, HI) is None
    assert _clip_segment(np.array([0.5, 2.0, 0.5]), np.array([0.5, 2.0, 0.9]), LO, HI) is None   # parallel, outside
    inside = np.array([[0.2, 0.2, 0.2], [0.8, 0.7, 0.6]])
    assert np.allclose(_clip_segment(inside[0], inside[1], LO, HI), inside)


def test_polyline_keeps_only_its_visible_pieces():
    line = np.array([[-1.0, 0.5, 0.5], [0.5, 0.5, 0.5], [0.5, 3.0, 0.5], [2.0, 3.0, 0.5]])
    pieces = _clipped(line, (LO, HI))
    assert len(pieces) == 2
    assert np.allclose(pieces[0], [[0.0, 0.5, 0.5], [0.5, 0.5, 0.5]])
    assert np.allclose(pieces[1], [[0.5, 0.5, 0.5], [0.5, 1.0, 0.5]])
    assert _clipped(line, None)[0] is line
