# The thesis's comparison (Ch. VI-B: Table 4, Fig. 32) on the thesis rig: a simulated wire and
# sensors calibrated to what the thesis reports of its own rig (Ch. VI-A's identification,
# Table 3; Ch. VI-B's step times), frozen in commit 51855ed before any of these tracking runs
# was made (docs/thesis-rig.md). Read by `smaexp report experiments/thesis-rig/suite.yaml`.
#
# Columns, each labelled for what it is:
#   PI                  the thesis's PI position controller, gains tuned on this rig
#   KP model            the adaptive inverse KP controller with the thesis's settings (K = 10,
#                       gamma 10, theta >= 0, the 123 s identification's weights, no window);
#                       its command memory follows the wire (our fix, see sine_kp_thesis.yaml)
#   KP model (Fig. 20 literally)  the same with the command memory driven by the reference
#   O.P. network        the adaptive inverse GLO-MAP controller with the thesis's settings
#                       (the Ch. V-F networks identified on this rig, gains 10 I / 0.15 I)
#   KP + PI             ours: the inverse KP model as feed-forward plus a position PI (tuned)
#   perfect inverse     simulation only: the wire's true inverse through the same inner loop
#                       (the error budget's floor)
#   fastest-cooling bang-bang  simulation only: full drive below the reference, 0 V above it,
#                       from the wire's true displacement (the fastest-cooling bound of issue 9:
#                       a bound for controllers that do not anticipate the reference's turns)
# plus the identification runs (Ch. VI-A, V-F) shown beside Table 3, and a sensitivity map of
# the sinusoid over frequency and amplitude (the thesis gives neither).
name: thesis-rig
description: PI vs the adaptive inverse KP and GLO-MAP controllers (thesis settings) vs KP + PI on the thesis rig (Ch. VI-B), its identification beside Table 3 (Ch. VI-A), an error budget and a sensitivity map
metrics:
  skip_s: 10.0        # RMS error after the first 10 s, as the Flexinol suite
  step_skip_s: 10.0
runs:
  - {spec: sine_pi.yaml, label: PI}
  - {spec: sine_kp_thesis.yaml, label: KP model}
  - {spec: sine_glomap_thesis.yaml, label: O.P. network}
  - {spec: sine_kp_pi.yaml, label: KP + PI}
  - {spec: sine_kp_thesis.yaml, label: KP model (Fig. 20 literally), set: [controller.command_history=reference]}
  - {spec: sine_oracle.yaml, label: perfect inverse}
  - {spec: sine_bound.yaml, label: fastest-cooling bang-bang}
  - {spec: step_pi.yaml, label: PI}
  - {spec: step_kp_thesis.yaml, label: KP model}
  - {spec: step_glomap_thesis.yaml, label: O.P. network}
  - {spec: step_kp_pi.yaml, label: KP + PI}
  - {spec: step_kp_thesis.yaml, label: KP model (Fig. 20 literally), set: [controller.command_history=reference]}
  - {spec: step_oracle.yaml, label: perfect inverse}
  - {spec: step_bound.yaml, label: fastest-cooling bang-bang}
  - {spec: ident_kp.yaml, label: KP identification (VI-A)}
  - {spec: fixed_kp.yaml, label: KP fixed after 123 s (VI-A)}
  - {spec: ident_glomap.yaml, label: O.P. identification (V-F)}
sensitivity:
  labels: [PI, KP model, O.P. network, KP + PI]
  frequency_hz: [0.025, 0.05, 0.1, 0.2]
  amplitude_mm: [2.0, 4.0, 6.0]
  periods: 2
  bound: sine_bound.yaml
