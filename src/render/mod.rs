//! A differentiable renderer: scenes as signed distance functions, sphere
//! traced from a pinhole camera, with derivatives of every pixel with
//! respect to the scene's parameters by the implicit function theorem at the
//! hit point. It produces the observations of the vision-in-the-loop systems
//! (thesis §5.3.1, appendix B.1.4–B.1.6).
