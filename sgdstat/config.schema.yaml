$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  sgdstat workflow configuration (config/config.yaml documents every key). The one home of
  every default: sgdstat.config.DEFAULTS reads them for the library and the command line.
  The enums are the library's names (the registry's models, the likelihood kinds, the
  engines, ...; tests/unit/test_config_schema.py checks them).
$defs:
  model: {type: string, enum: [sgd, beckmann, ggx]}
  likelihood: {type: string, enum: [gaussian_cbrt, student_t_cbrt, gaussian_log]}
  engine: {type: string, enum: [auto, compiled, symbolic]}
type: object
additionalProperties: false
properties:
  source:
    type: string
    enum: [synthetic, merl]
    default: synthetic
  merl_dir:
    type: string
    default: ""
  materials:
    oneOf:
      - type: string
        enum: [all]
      - type: array
        items: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9._+-]*$"}
        minItems: 1
    default: [brass, aluminium, green-plastic, blue-metallic-paint, dark-red-paint, red-fabric]
  synthetic:
    type: object
    additionalProperties: false
    default: {}
    properties:
      model: {$ref: "#/$defs/model", default: sgd}
      grid:
        type: array
        items: {type: integer, minimum: 1}
        minItems: 3
        maxItems: 3
        default: [45, 45, 90]
      noise: {type: string, enum: [gaussian-cbrt, gaussian-log, lognormal, student-t, none], default: gaussian-cbrt}
      sigma: {type: number, minimum: 0, default: 0.01}
      dof: {type: number, exclusiveMinimum: 0, default: 5.0}
      corr_length: {type: number, minimum: 0, default: 0.0}
      corr_sigma: {type: number, minimum: 0, default: 0.0}
      dropout: {type: number, minimum: 0, maximum: 0.99, default: 0.0}
      seed: {type: integer, minimum: 0, default: 2012}
  data:
    type: object
    additionalProperties: false
    default: {}
    properties:
      grazing_cut_deg: {type: number, exclusiveMinimum: 0, maximum: 90, default: 80.0}
      theta_d_cut_deg: {type: number, exclusiveMinimum: 0, maximum: 90, default: 90.0}
      weights: {type: string, enum: [uniform, solid_angle], default: uniform}
  fit:
    type: object
    additionalProperties: false
    default: {}
    properties:
      models:
        type: array
        items: {$ref: "#/$defs/model"}
        minItems: 1
        uniqueItems: true
        default: [sgd, beckmann, ggx]
      likelihood: {$ref: "#/$defs/likelihood", default: gaussian_cbrt}
      subsample: {type: integer, minimum: 0, default: 20000}
      seed: {type: integer, minimum: 0, default: 7}
      engine: {$ref: "#/$defs/engine", default: auto}
  posterior:
    type: object
    additionalProperties: false
    default: {}
    properties:
      model: {$ref: "#/$defs/model", default: sgd}
      subsample: {type: integer, minimum: 0, default: 4000}
      scale: {type: string, enum: [sandwich, temper, none], default: sandwich}
      exact_draws: {type: integer, minimum: 20, default: 200}
      nwalkers: {type: integer, minimum: 4, default: 32}
      max_steps: {type: integer, minimum: 100, default: 20000}
      moves: {type: string, enum: [laplace, de, stretch], default: laplace}
      tau_factor: {type: number, minimum: 1, default: 50}
      ess_min: {type: number, minimum: 0, default: 800}
      rhat_max: {type: number, exclusiveMinimum: 1, default: 1.02}
      seed: {type: integer, minimum: 0, default: 11}
      engine: {$ref: "#/$defs/engine", default: auto}
      priors:
        description: overrides of sgdstat.posterior.priors.default_priors(), same layout
        type: object
        default: {}
        additionalProperties:
          type: object
  g1:
    type: object
    additionalProperties: false
    default: {}
    properties:
      draws: {type: integer, minimum: 10, default: 400}
      seed: {type: integer, minimum: 0, default: 13}
  export:
    type: object
    additionalProperties: false
    default: {}
    properties:
      draws: {type: integer, minimum: 1, default: 10}
      seed: {type: integer, minimum: 0, default: 23}
  render:
    type: object
    additionalProperties: false
    default: {}
    properties:
      enabled: {type: boolean, default: true}
      size: {type: integer, minimum: 16, default: 256}
      spp: {type: integer, minimum: 1, default: 64}
      lighting: {type: string, enum: [sky, point], default: sky}
      seed: {type: integer, minimum: 0, default: 17}
      engine: {$ref: "#/$defs/engine", default: auto}
  validate:
    type: object
    additionalProperties: false
    default: {}
    properties:
      blocks:
        description: held-out blocks of the MERL grid, each refitted and predicted on its own
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [axis, deg]
          properties:
            axis: {type: string, enum: [theta_h, theta_d, phi_d]}
            deg:
              type: array
              items: {type: number, minimum: 0, maximum: 180}
              minItems: 2
              maxItems: 2
        default: [{axis: phi_d, deg: [60, 90]}, {axis: theta_d, deg: [30, 40]}]
      level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
      draws: {type: integer, minimum: 20, default: 200}
      seed: {type: integer, minimum: 0, default: 23}
  sbc:
    type: object
    additionalProperties: false
    default: {}
    properties:
      replications: {type: integer, minimum: 10, default: 200}
      model: {$ref: "#/$defs/model", default: sgd}
      likelihood: {type: string, enum: [gaussian_cbrt, gaussian_log], default: gaussian_cbrt}
      grid:
        type: array
        items: {type: integer, minimum: 2}
        minItems: 3
        maxItems: 3
        default: [16, 16, 32]
      steps: {type: integer, minimum: 100, default: 1000}
      burn: {type: integer, minimum: 0, default: 300}
      seed: {type: integer, minimum: 0, default: 19}
      variants:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: string
          enum: [iid, misfit, misfit_subsample, misfit_temper, misfit_none]
        default: [iid, misfit, misfit_subsample, misfit_none]
