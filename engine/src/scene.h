/* scene.h: the resolved, typed description of one simulation.
 *
 * Every field here is filled from the parameter table in params.c (one entry per field, with
 * its unit, default, limits and help). Nothing else sets a scene: change the table, not this
 * struct alone. SI units throughout. */
#ifndef SEDSIM_SCENE_H
#define SEDSIM_SCENE_H

#include "contact.h" /* enum CollisionModel */

#include <stdbool.h>

/* Choice lists: the order must match the choice strings in params.c. */
enum FluidProfile { PROFILE_STILL, PROFILE_UNIFORM, PROFILE_LINEAR, PROFILE_LOG, PROFILE_POWER,
                   PROFILE_TABLE };
enum DragLaw { DRAG_NONE, DRAG_CONSTANT, DRAG_STOKES, DRAG_SCHILLER_NAUMANN };
enum BedKind { BED_NONE, BED_FLAT, BED_ROUGH, BED_LATTICE };
enum TopKind { TOP_WALL, TOP_OPEN };
enum Placement { PLACE_POINT, PLACE_RANDOM, PLACE_LATTICE, PLACE_LIST };
enum CollisionSearch { SEARCH_CELLS, SEARCH_ALL_PAIRS };
enum DistributionKind { DIST_FIXED, DIST_UNIFORM, DIST_NORMAL, DIST_LOGNORMAL };

/* A grain property: one value for all grains, or drawn per grain from a distribution
 * (uniform on [min, max]; normal or lognormal with the given mean and standard deviation of
 * the property itself, truncated to [min, max]). */
typedef struct Distribution {
    int kind;                  /* enum DistributionKind */
    double value;              /* DIST_FIXED */
    double mean, std, min, max;
} Distribution;

/* One grain of initial.placement=list; diameter and density 0 mean "from particles.*". */
typedef struct ListedGrain {
    double position[3], velocity[3];
    double diameter, density;
} ListedGrain;
enum Integrator { INT_EULER, INT_NSV, INT_VERLET, INT_RK4, INT_EXPONENTIAL };
enum ParallelMode { MODE_REPLICATED, MODE_DOMAIN };
enum ForcePrecision { PRECISION_DOUBLE, PRECISION_SINGLE };

typedef struct Scene {
    /* particles */
    int count;                 /* number of grains */
    Distribution diameter_dist; /* m */
    Distribution density_dist;  /* kg/m^3 */
    double diameter;           /* m: the fixed value, or the distribution's mean */
    double density;            /* kg/m^3: likewise */
    /* fluid */
    double fluid_density;      /* kg/m^3 */
    double viscosity;          /* Pa s (dynamic) */
    int profile;               /* enum FluidProfile */
    double velocity;           /* m/s: uniform speed, or surface speed (linear, power) */
    double shear_velocity;     /* m/s: u* of the log law */
    double roughness;          /* m: Nikuradse k_s of the log law; z0 = k_s/30 */
    double depth;              /* m: flow depth H */
    double power_exponent;     /* p of the power law u = U (z/H)^p */
    bool turbulence;           /* turbulent fluctuations of the flow each grain sees */
    double turbulence_intensity_u, turbulence_intensity_w; /* sigma/u* at the bed */
    double turbulence_time;    /* s: their integral time scale (0: kappa k_s / u*) */
    int table_rows;            /* fluid.table: u(z) samples, z increasing (malloc'd) */
    double *table_z, *table_u; /* m, m/s */
    /* forces */
    double gravity;            /* m/s^2, acting along -z (along the bed's normal) */
    double bed_slope;          /* degrees: the bed's inclination, gravity tilted towards +x */
    bool buoyancy;
    int drag;                  /* enum DragLaw */
    double drag_coefficient;   /* Cd for the constant law */
    bool lift;
    double lift_coefficient;   /* CL */
    bool added_mass;
    bool magnus;               /* Magnus force on a spinning grain */
    double magnus_coefficient; /* C of the Magnus force (1: Rubinow and Keller) */
    double spin[3];            /* rad/s: every grain's angular velocity at t = 0 */
    bool spin_decay;           /* viscous torque slows the spin (Stokes rotation) */
    double added_mass_coefficient; /* Cm */
    int force_precision;       /* enum ForcePrecision: arithmetic of the force law */
    /* bed */
    int bed_kind;              /* enum BedKind */
    double bed_restitution;    /* normal coefficient of restitution at the bed */
    double bed_tangential_restitution; /* kept fraction of the along-bed velocity at impact */
    double bed_grain_diameter; /* m: fixed grains of the rough bed (0: the grains' mean) */
    double bed_size_spread;    /* relative half-width of the random bed's uniform sizes */
    int bed_seed;              /* seed of the random bed */
    double bed_friction;       /* Coulomb sliding friction coefficient at the bed */
    double bed_rolling_friction; /* rolling resistance coefficient at the bed */
    /* collisions between grains */
    int collision_model;       /* enum CollisionModel */
    double collision_restitution;
    int collision_search;      /* enum CollisionSearch */
    double contact_stiffness;  /* N/m, soft contacts */
    double collision_skin;     /* m: neighbour-list margin (0: 0.4 x the largest diameter) */
    double collision_friction; /* Coulomb mu between grains */
    double collision_tangential_restitution; /* Walton's beta0 (hard spheres) */
    double contact_tangential_stiffness; /* N/m, soft (0: 2/7 of contact_stiffness) */
    double contact_tangential_damping;   /* soft: gamma_t / gamma_n */
    /* domain */
    double domain_size[3];     /* m; periodic in x and y */
    int top;                   /* enum TopKind: the lid at z = Lz */
    /* initial condition */
    double initial_position[3]; /* m */
    double initial_velocity[3]; /* m/s */
    int placement;             /* enum Placement */
    double region_min[3], region_max[3]; /* m: where random and lattice place grains */
    int seed;
    double velocity_spread;    /* m/s: standard deviation added to each velocity component */
    bool with_flow;            /* grains not listed start with the flow's u(z) added */
    int n_listed;
    ListedGrain *listed;       /* initial.grains (placement=list), malloc'd */
    /* time */
    double dt;                 /* s */
    double duration;           /* s */
    int integrator;            /* enum Integrator */
    bool nsv_half_term;        /* the lesson's optional 1/2 a dt^2 position term */
    double max_speed;          /* m/s: a grain faster than this is a numerical blow-up */
    bool allow_unstable;       /* run a dt past the integrator's stability limit anyway */
    /* output */
    double output_interval;    /* s between frames */
    double output_flush_interval; /* s of wall time a frame may wait in memory */
    bool output_csv;
    double progress_lines;     /* number of progress lines printed over a run */
    /* parallel */
    int parallel_mode;         /* enum ParallelMode */
} Scene;

#endif
