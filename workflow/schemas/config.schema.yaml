$schema: "https://json-schema.org/draft/2020-12/schema"
title: hlcreep pipeline configuration
description: >
  Scenes (figure panels) with the sweeps they need, the solver defaults, the
  exact flow curves and analysis options. Every number is typed: YAML reads
  1e-5 or 1.0e4 as strings, write 1.0e-5 and 1.0e+4.
type: object
additionalProperties: false
required: [defaults, scenes]

definitions:
  alpha_value:
    type: number
    exclusiveMinimum: 0
    exclusiveMaximum: 0.5
    description: coupling alpha; a yield stress exists only for alpha < 1/2
  positive:
    type: number
    exclusiveMinimum: 0
  linrange:
    type: object
    additionalProperties: false
    required: [start, stop, step]
    properties:
      start: {type: number}
      stop: {type: number}
      step: {type: number, exclusiveMinimum: 0}
  logrange:
    type: object
    additionalProperties: false
    required: [log10_start, log10_stop, log10_step]
    properties:
      log10_start: {type: number}
      log10_stop: {type: number}
      log10_step: {type: number, exclusiveMinimum: 0}
  alpha_list:
    oneOf:
      - type: array
        minItems: 1
        items: {$ref: "#/definitions/alpha_value"}
      - {$ref: "#/definitions/linrange"}
  s_d_list:
    oneOf:
      - type: array
        minItems: 1
        items: {$ref: "#/definitions/positive"}
      - {$ref: "#/definitions/linrange"}
  dsigma_list:
    oneOf:
      - type: array
        minItems: 1
        items: {type: number, minimum: -1, maximum: 1}
      - {$ref: "#/definitions/linrange"}
  gdot_list:
    oneOf:
      - type: array
        minItems: 1
        items: {$ref: "#/definitions/positive"}
      - {$ref: "#/definitions/logrange"}
  solver_options:
    type: object
    additionalProperties: false
    properties:
      t_end: {$ref: "#/definitions/positive"}
      strain_end: {$ref: "#/definitions/positive"}
      rtol: {type: number, exclusiveMinimum: 0, maximum: 0.1}
      ppd: {type: integer, minimum: 1, maximum: 1000}
      scheme: {type: string, enum: [fv, paper]}
  sweep:
    type: object
    additionalProperties: false
    required: [protocol, alpha]
    properties:
      protocol: {type: string, enum: [creep, startup, first_activation, flow_curve]}
      alpha: {$ref: "#/definitions/alpha_list"}
      s_d: {$ref: "#/definitions/s_d_list"}
      dsigma: {$ref: "#/definitions/dsigma_list"}
      gdot: {$ref: "#/definitions/gdot_list"}
      t_end: {$ref: "#/definitions/positive"}
      strain_end: {$ref: "#/definitions/positive"}
      rtol: {type: number, exclusiveMinimum: 0, maximum: 0.1}
    allOf:
      - if: {properties: {protocol: {enum: [creep, first_activation]}}}
        then:
          required: [s_d, dsigma]
          not: {required: [gdot]}
      - if: {properties: {protocol: {const: startup}}}
        then:
          required: [s_d, gdot]
          not: {required: [dsigma]}
      - if: {properties: {protocol: {const: flow_curve}}}
        then:
          not:
            anyOf:
              - required: [s_d]
              - required: [dsigma]

  scene:
    type: object
    additionalProperties: false
    required: [sweeps]
    properties:
      sweeps:
        type: array
        minItems: 1
        items: {$ref: "#/definitions/sweep"}
      plot:
        type: object
        additionalProperties: false
        properties:
          panel_alpha: {$ref: "#/definitions/alpha_value"}

properties:
  defaults:
    type: object
    additionalProperties: false
    required: [creep, startup, first_activation]
    properties:
      creep: {$ref: "#/definitions/solver_options"}
      startup: {$ref: "#/definitions/solver_options"}
      first_activation: {$ref: "#/definitions/solver_options"}
  flow_curve:
    type: object
    additionalProperties: false
    required: [alpha, gdot]
    properties:
      alpha: {$ref: "#/definitions/alpha_list"}
      gdot: {$ref: "#/definitions/gdot_list"}
  analysis:
    type: object
    additionalProperties: false
    properties:
      min_points: {type: integer, minimum: 4, description: "3-parameter fits need >= 4 points"}
  scenes:
    type: object
    minProperties: 1
    additionalProperties: false
    properties:
      fig1a: {$ref: "#/definitions/scene"}
      fig1b: {$ref: "#/definitions/scene"}
      fig2a: {$ref: "#/definitions/scene"}
      fig2b: {$ref: "#/definitions/scene"}
      fig2c: {$ref: "#/definitions/scene"}
      fig2d: {$ref: "#/definitions/scene"}
      figS1a: {$ref: "#/definitions/scene"}
      figS1b: {$ref: "#/definitions/scene"}
      figS2a: {$ref: "#/definitions/scene"}
      figS2b: {$ref: "#/definitions/scene"}
      figS2c: {$ref: "#/definitions/scene"}
      figS2d: {$ref: "#/definitions/scene"}
      figX_static_yield: {$ref: "#/definitions/scene"}
