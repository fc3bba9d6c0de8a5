/* plant.c - motor, gearbox, encoder and tendon integration (semi-implicit Euler, stiction
 * handled exactly: a shaft at rest stays at rest while the net torque is below Coulomb
 * friction). SI units as plant.h. */
#include "plant.h"
#include <math.h>

#define TWO_PI 6.283185307179586

double sim_theta_of_counts(const sim_motor_params *p, double counts)
{
    return counts * TWO_PI / p->encoder_cpr;
}

double sim_counts_exact(const sim_motor *m)
{
    return m->theta_rad * m->p.encoder_cpr / TWO_PI;
}

int32_t sim_encoder(const sim_motor *m)
{
    return (int32_t)floor(sim_counts_exact(m) + 0.5);
}

double sim_tension(const sim_motor *m, double c_plan, double t0_n)
{
    if (m->snapped) {
        return 0.0;
    }
    /* pay-out (m) per count: the spool arc of one count */
    double m_per_count = TWO_PI / m->p.encoder_cpr / m->p.gear_ratio * m->p.spool_radius_m;
    double short_of_plan = (c_plan - sim_counts_exact(m)) * m->p.count_sign * m_per_count;
    double t = t0_n + m->p.stiffness_n_per_m * short_of_plan + m->jam_extra_n;
    return t > 0.0 ? t : 0.0;     /* a tendon cannot push */
}

void sim_motor_step(sim_motor *m, double duty, double c_plan, double t0_n, double dt)
{
    const sim_motor_params *p = &m->p;
    m->jam_extra_n += m->jam_rate_n_per_s * dt;
    m->tension_n = sim_tension(m, c_plan, t0_n);
    if (m->stalled) {
        m->omega_rad_s = 0.0;
        return;
    }
    double v = duty * p->supply_v;
    double torque = p->kt_nm_per_a * (v - p->ke_v_s_per_rad * m->omega_rad_s) / p->resistance_ohm;
    /* the tendon pulls the spool towards pay-out */
    double load = p->count_sign * m->tension_n * p->spool_radius_m / p->gear_ratio;
    double net = torque + load - p->viscous_nm_s_per_rad * m->omega_rad_s;
    double w = m->omega_rad_s;
    if (w == 0.0 && fabs(net) <= p->coulomb_nm) {
        return;                                        /* stiction */
    }
    double dir = (w != 0.0) ? (w > 0.0 ? 1.0 : -1.0) : (net > 0.0 ? 1.0 : -1.0);
    double w_new = w + dt * (net - dir * p->coulomb_nm) / p->inertia_kg_m2;
    if (w != 0.0 && w_new * w < 0.0) {
        w_new = 0.0;                                   /* friction stops, never reverses */
    }
    m->omega_rad_s = w_new;
    m->theta_rad += dt * w_new;
}
