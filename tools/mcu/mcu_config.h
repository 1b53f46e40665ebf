/* tinyq firmware — core configuration for the demo (TQ_USER_CONFIG): a failed TQ_ASSERT
 * prints its line through semihosting and exits with status 2. */
#ifndef TINYQ_MCU_CONFIG_H
#define TINYQ_MCU_CONFIG_H

void tq_mcu_assert_fail(const char *file, int line);
#define TQ_ASSERT(cond) ((cond) ? (void)0 : tq_mcu_assert_fail(__FILE__, __LINE__))

#endif
