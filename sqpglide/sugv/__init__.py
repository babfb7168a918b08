"""The application: the longitudinal SUGV model (Eqs. 3.26-3.34), airframes and scenarios, the
batched RK4 integrator with its first-crossing stop, uncontrolled flights, the range problem
(Eqs. 4.29-4.45) and the airframe calibration."""
