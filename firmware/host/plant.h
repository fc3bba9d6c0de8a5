/* plant.h - the simulated robot side of one motor: DC motor (torque constant, back-EMF,
 * winding resistance, inertia, Coulomb and viscous friction), gearbox and spool, quadrature
 * encoder (quantised), and the tendon as a stiff spring that cannot push, linearised about the
 * planned shape. SI inside: V, ohm, N m/A, V s/rad, kg m^2, N m, rad, m, N; encoder counts as
 * the schedule counts them. Parameter values come from planner/simulate/assumed.py. */
#ifndef SIM_PLANT_H
#define SIM_PLANT_H
#include <stdint.h>

typedef struct sim_motor_params {
    double supply_v, resistance_ohm, kt_nm_per_a, ke_v_s_per_rad, inertia_kg_m2;
    double coulomb_nm, viscous_nm_s_per_rad, gear_ratio, spool_radius_m, encoder_cpr;
    double count_sign;           /* +1: a rising count pays the tendon out */
    double stiffness_n_per_m;    /* tendon in series with the section, per tendon */
    double load_noise_n;         /* load-cell noise, standard deviation */
} sim_motor_params;

typedef struct sim_motor {
    sim_motor_params p;
    double theta_rad, omega_rad_s;   /* motor shaft, + = count direction */
    double tension_n;
    int stalled, snapped;
    double jam_rate_n_per_s, jam_extra_n;
} sim_motor;

/* Motor shaft angle (rad) at count c. */
double sim_theta_of_counts(const sim_motor_params *p, double counts);
/* Unquantised count of the shaft angle. */
double sim_counts_exact(const sim_motor *m);
/* Quantised encoder count. */
int32_t sim_encoder(const sim_motor *m);
/* Tension (N) for planned count c_plan and planned tension t0 at the shaft's position. */
double sim_tension(const sim_motor *m, double c_plan, double t0_n);
/* Advance dt (s) with PWM fraction duty in [-1, 1]; c_plan, t0_n as sim_tension. */
void sim_motor_step(sim_motor *m, double duty, double c_plan, double t0_n, double dt);
#endif
