"""Progress lines: what is done, the time so far, the ETA at the pace so far."""

from crossdex.progress import duration, progress_line


def test_progress_line_projects_the_pace_so_far():
    assert progress_line(0, 16, 12.0, "episodes") == "0/16 episodes, 12 s, ETA unknown"
    assert progress_line(4, 16, 20.0, "poses") == "4/16 poses, 20 s, ETA 60 s"
    assert progress_line(20, 200, 60.0, "epochs") == "20/200 epochs, 60 s, ETA 9 min"
    assert duration(89.4) == "89 s" and duration(600.0) == "10 min"
