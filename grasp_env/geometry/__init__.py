"""Image and camera geometry shared by the env and the agents: numpy only, no MuJoCo.

* :mod:`~grasp_env.geometry.rectangles`: oriented grasp rectangles in the image;
* :mod:`~grasp_env.geometry.camera`: the pinhole camera model (OpenCV axes);
* :mod:`~grasp_env.geometry.grasp_pose`: rectangle <-> vertical grasp pose;
* :mod:`~grasp_env.geometry.metrics`: the field's rectangle metric (it loads shapely).
"""
