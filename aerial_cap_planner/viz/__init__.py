"""3-D views of scenes, plans and robot motions in the browser (plotly; no server, one HTML file).

`figure.view_figure` draws a `Scene` (the obstacles, the inspection surface highlighted, the robot model) with any
number of paths, search trees and markers, and animates the robot along a `Motion`; `page.write_page` writes the
figure as one self-contained HTML page; `plan_file.plan_view` turns a plan.json into those inputs (what
`aerial-cap view` does).
"""
