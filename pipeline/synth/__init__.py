"""The virtual subject: realistic lab sessions in the real file formats, with their truth.

- :mod:`pipeline.synth.subject`: :class:`~pipeline.synth.subject.VirtualSubject`, the paper's
  Table-1 people with a de Leva (1996) body (:mod:`pipeline.synth.deleva`; not the pipeline's
  Hanavan model) and nominal model parameters.
- :mod:`pipeline.synth.protocol`: how each jump's touchdown state and variability are drawn.
- :mod:`pipeline.synth.trial`: the physics timeline of a session, jump by jump (standing,
  countermovement, flight, the landing simulated with
  :func:`pipeline.model.simulate.simulate_landing` under the virtual human's own CoP law), on the
  grid and builder of :mod:`pipeline.synth.timeline`; :mod:`pipeline.synth.recovery`: what
  follows a landing (settling, recovery steps and arm movements, walking back).
- :mod:`pipeline.synth.skeleton`: posing the 32 Kinect joints so the de Leva CoM is the
  simulated CoM and the knee angle is alpha(r) (docs/model.md §2).
- :mod:`pipeline.synth.devices`: clocks, camera pose, Kinect frames (noise, dropouts,
  bystanders, IMU) and the belt log; :mod:`pipeline.synth.insoles`: Moticon insole samples.
- :mod:`pipeline.synth.study`: :func:`~pipeline.synth.study.generate_session`,
  :func:`~pipeline.synth.study.write_session`, :func:`~pipeline.synth.study.write_study`
  (``jumplab simulate``).
"""
