"""Analysis tools of the closed loop: linearization about trim points, actuator saturation."""
